# Objects for the planner's task layer to move, in order (/<robot>/task, reliable,
# volatile: a task is not replayed to a restarted planner; resend it until task_state's
# task_seq shows it — a resend of the task taken last is ignored). The field order is the
# wire (CDR) order: the Rust type rgf_ros::msgs::rgf::PickPlaceTask matches it field by
# field.
#
# Taken only while no task runs (none yet, or the last one ended) and the hand holds
# nothing: a task arriving while another moves an object is refused and counted
# (replacing it mid-carry could drop what the hand holds), as is one while the hand is
# heard holding (or, after a task stopped holding its object, not heard): a task starts
# by opening the hand. Refused whole on any bad job (the planner's grasp candidate checks,
# on both grasp and place), an empty or over-long list (more than 16 jobs), or a seq not
# above the last task taken.

# stamp: when sent; frame_id: world.
std_msgs/Header header
# Strictly increasing across tasks.
uint64 seq
rgf_msgs/PickPlaceJob[] jobs
