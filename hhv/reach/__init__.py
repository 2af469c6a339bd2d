"""Reachability: flowpipes of linear systems, sound in dense time."""
