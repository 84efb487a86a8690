"""navlab.estimator"""
