"""The simulated workcell: MuJoCo scenes (table, task objects, two RY-H2 hands) behind the emulators."""
