name: simple_tag
hidden: 128          # MLP width of actors and critics: a width (2 layers) or a list of widths
env: 
  num_good: 1          # prey (good agents)
  num_adversaries: 3   # predators (adversaries)
  num_obstacles: 2     # obstacles (landmarks); the paper's Table 3: 3
  good_max_speed: 1.3  # the prey's max speed (predators 1.0): the paper's PP1; 2.0 is its PP2 (at accel 4 the
                       # prey tops out at 0.4 x accel = 1.6 below a cap of 2.0: good_accel >= 5 reaches 2.0)
  good_accel: 4.0      # the prey's acceleration (predators 3.0), openai's; the study's accel5 lever sets 5
  shaped: false        # openai's `shape` flag (off as released): +0.1 x distances for the prey, -0.1 x nearest for predators
