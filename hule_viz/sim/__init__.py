"""hule_viz.sim"""
