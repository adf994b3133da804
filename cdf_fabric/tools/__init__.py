"""Fabric-wide tools that belong to no device: router, echo, doctor."""
