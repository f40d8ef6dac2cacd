"""facedb"""
