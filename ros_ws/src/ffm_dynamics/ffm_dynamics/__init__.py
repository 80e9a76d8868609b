"""ffm_dynamics: reduced dynamics of a free-flying manipulator (core library, nodes, tools)."""
