# The planner's task layer (/<robot>/task_state, reliable, transient-local): published at
# every planner cycle while a task runs (also cycles without a fresh joint state, whose
# phase clock stops) and at the cycle it ends; nothing before the first task is taken.
# The field order is the wire (CDR) order: the Rust type rgf_ros::msgs::rgf::TaskState
# matches it field by field.

# stamp: the planner cycle.
std_msgs/Header header
# The task taken last (its PickPlaceTask.seq).
uint64 task_seq
# The phase: approach, grasp, close, lift, carry, place, open, retreat, home; empty once
# the task ended.
string phase
# The current job (index into the task's jobs) and its object (grasp.object); while going
# home and after the end, job = jobs and object is empty.
uint32 job
string object
# The hand is heard holding an object (the controller's gripper_state, fresh and without
# a fault; false when not heard — the task itself then assumes it still holds).
bool held
# Jobs in the task, and how the ended ones ended.
uint32 jobs
uint32 placed
uint32 timeouts
uint32 grasp_failures
uint32 drops
# Grasps retried after closing on nothing.
uint32 retries
# The task ended holding its object (a phase with it in the hand timed out).
bool stopped_holding
# The task ended because the held object was lost.
bool stopped_dropped
# The tool got back to its start pose after the last job.
bool home_reached
