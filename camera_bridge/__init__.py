"""Camera bridge: RealSense / UVC / emulated cameras -> camera/{name}/color, depth and info."""
