"""navlab.export"""
