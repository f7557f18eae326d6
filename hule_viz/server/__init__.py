"""hule_viz.server"""
