"""phri_analysis.simulate"""
