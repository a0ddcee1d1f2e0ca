"""Peer benchmarks: the Reward Machines suite's metric and published constants."""
