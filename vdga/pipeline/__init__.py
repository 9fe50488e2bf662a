"""vdga.pipeline"""
