"""vdga.odometry"""
