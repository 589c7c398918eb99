every: 1.0            # time between time-series rows
snapshot_every: 50.0  # time between snapshots (0: first and last only)
bin_width: 5.01       # density bins along the slope
flush_every_s: 10.0
checkpoint_every_s: 60.0
progress: auto        # auto | bar | log | none
log_every_s: 30.0
