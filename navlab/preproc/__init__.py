"""navlab.preproc"""
