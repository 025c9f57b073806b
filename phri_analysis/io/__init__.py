"""phri_analysis.io"""
