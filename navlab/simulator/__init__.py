"""navlab.simulator"""
