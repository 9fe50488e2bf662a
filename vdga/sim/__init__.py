"""vdga.sim"""
