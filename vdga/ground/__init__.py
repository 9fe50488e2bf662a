"""vdga.ground"""
