"""navlab.plot"""
