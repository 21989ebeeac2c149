"""What the paper report runs: flows, layouts, episode counts per scale, and the paper's own figures."""
CYLINDERS = ("oscillating_cylinder", "single_cylinder", "double_cylinder")   # the paper's column order
LAYOUTS = ("vertical", "l_shaped", "grid")
PRETTY = {"oscillating_cylinder": "Oscillating single cylinder", "single_cylinder": "Static single cylinder",
          "double_cylinder": "Static double cylinder", "double_gyre": "Double gyre", "quad_gyre": "Quad gyre",
          "vertical": "Vertical spawn", "l_shaped": "L-shaped spawn", "grid": "Grid spawn (10x10)",
          "random": "Random spawn"}
OCEAN_FILES = ("met_arctic20km_2017-02.nc", "noaa_rtofs_washington_2024-10.nc")
PAPER_TABLE1 = {"oscillating_cylinder": (95, 80, 94.33), "single_cylinder": (100, 90, 92.98),
                "double_cylinder": (70, 95, 95.3)}
PAPER_TABLE2 = {"oscillating_cylinder": ((111.38, 28.48), (164.79, 8.54), (183.68, 25.42), 35.89),
                "single_cylinder": ((80.97, 18.93), (161.30, 9.23), (174.26, 17.31), 51.67),
                "double_cylinder": ((98.40, 21.93), (166.47, 8.65), (179.72, 24.23), 43.07)}

SCALES = {
    # episodes per job; grid = 100 points x 5 flow initialisations at full scale
    "full": {"vertical": 100, "l_shaped": 100, "grid": 500, "energy": 50, "general": 100, "traj": 3,
             "traj_general": 8, "oracle": 3, "chunk": 10, "converge_seconds": 900.0, "converge_levels": 7},
    # what one session's leftover CPU affords: 20 episodes per table cell, the grid's
    # 100 points once, the same seeds and code as full (results/ says which scale made it)
    "medium": {"vertical": 20, "l_shaped": 20, "grid": 100, "energy": 20, "general": 20, "traj": 3,
               "traj_general": 4, "oracle": 2, "chunk": 10, "converge_seconds": 60.0, "converge_levels": 5},
    "quick": {"vertical": 2, "l_shaped": 2, "grid": 10, "energy": 2, "general": 2, "traj": 1,
              "traj_general": 2, "oracle": 1, "chunk": 5, "converge_seconds": 5.0, "converge_levels": 3},
}
