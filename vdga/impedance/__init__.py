"""vdga.impedance"""
