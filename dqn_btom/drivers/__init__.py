"""Simulated drivers: Bayesian-Theory-of-Mind generative models (perceive -> desire -> act)."""

from dqn_btom.drivers.model import ACCELERATE, ACTIONS, BRAKE, NONE, DriverConfig, DriverModel, load_driver

__all__ = ["ACCELERATE", "ACTIONS", "BRAKE", "NONE", "DriverConfig", "DriverModel", "load_driver"]
