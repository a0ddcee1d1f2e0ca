"""The worlds of the Reward Machines benchmark (Toro Icarte et al., JAIR 2022)."""
