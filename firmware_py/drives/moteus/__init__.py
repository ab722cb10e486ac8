"""The moteus drive family: two mjbots moteus servos on CAN FD."""
