"""Emulated arm driver: a kinematic arm behind `arm/{side}/command` -> `arm/{side}/state`."""
