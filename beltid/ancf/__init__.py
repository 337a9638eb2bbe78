"""ancf"""
