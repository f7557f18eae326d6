"""hule_viz.analysis"""
