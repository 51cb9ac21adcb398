"""Pre-grasp rotation planning for transport tasks (Chang, Srinivasa, Pollard, ICRA 2010)."""
