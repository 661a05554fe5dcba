"""Design: choose Kp, Kf, Kd for stiffness against slew drag under delay, and verify them."""
