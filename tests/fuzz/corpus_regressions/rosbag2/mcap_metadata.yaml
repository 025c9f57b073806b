rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    condition: identification
    subject: holder
    trial: '0'
  duration:
    nanoseconds: 60000000
  files:
  - duration:
      nanoseconds: 60000000
    message_count: 251
    path: rosbag2.mcap
    starting_time:
      nanoseconds_since_epoch: 1700389508000000000
  message_count: 251
  relative_file_paths:
  - rosbag2.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1700389508000000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 61
    topic_metadata:
      name: /ft/robot
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/WrenchStamped
      type_description_hash: 
        RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77
  - message_count: 61
    topic_metadata:
      name: /ft/human
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/WrenchStamped
      type_description_hash: 
        RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77
  - message_count: 61
    topic_metadata:
      name: /robot/ee_pose
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/PoseStamped
      type_description_hash: 
        RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
  - message_count: 61
    topic_metadata:
      name: /robot/cmd_twist
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/TwistStamped
      type_description_hash: 
        RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64
  - message_count: 7
    topic_metadata:
      name: /qualisys/human/pose
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/PoseStamped
      type_description_hash: 
        RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
  version: 9
