# The latent state of a deployed beta-VAE controller at one control tick.
std_msgs/Header header
float32[] mu                    # encoder mean
float32[] log_var               # encoder log variance
float32[] z                     # latent as handed to the decoder (drive dims overwritten)
uint32[] drive_dims             # latent dimensions overwritten by the drive signal
float32[] drive_value           # drive value per drive dimension
float64 phase                   # drive phase, rad
uint32 stance_counter           # ticks the phase has been held at a multiple of pi
