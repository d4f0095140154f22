"""Numerical schemes: gridded (eqs. 12-13), CSPM (eqs. 15-17), moment-corrected."""
