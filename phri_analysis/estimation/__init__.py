"""phri_analysis.estimation"""
