"""The ODrive drive family: two ODrive axes on CANSimple."""
