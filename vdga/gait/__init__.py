"""vdga.gait"""
