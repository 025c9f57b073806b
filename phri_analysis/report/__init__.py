"""phri_analysis.report"""
