"""vdga.calib"""
