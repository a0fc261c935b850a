# The nominal model with measurement noise only.
noise_sigma_mm: 0.01
