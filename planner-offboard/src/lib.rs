//! RGF grasp planner (see the planner issue).
