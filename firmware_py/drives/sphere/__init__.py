"""The native drive family: motor controllers that speak ``sphere.dbc``."""
