"""phri_analysis.study"""
