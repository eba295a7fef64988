cmake_minimum_required(VERSION 3.8)
project(shared_attention_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Candidate.msg"
  "msg/Attention.msg"
  "msg/AttentionEvent.msg"
  "msg/DirectAttention.msg"
  DEPENDENCIES std_msgs
)

ament_package()
