"""The command-line tools force_bag and force_param."""
