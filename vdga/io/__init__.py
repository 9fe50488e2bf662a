"""vdga.io"""
