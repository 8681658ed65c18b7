"""Analysis of drum-segregation run folders: pure numpy/pandas/matplotlib, no YADE."""
