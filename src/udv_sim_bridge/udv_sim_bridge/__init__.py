"""Simulated plant standing in for the lower computer: vehicle, COM sliders, sensors with seeded noise, lockstep and real-time clocks; and the scenario driver."""
