"""vdga.viz"""
