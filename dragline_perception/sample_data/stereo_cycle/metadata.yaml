rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    dragline_perception.baseline_m: '30.0'
  duration:
    nanoseconds: 49539333333
  files:
  - duration:
      nanoseconds: 49539333333
    message_count: 600
    path: stereo_cycle.mcap
    starting_time:
      nanoseconds_since_epoch: 1700000000196000000
  message_count: 600
  relative_file_paths:
  - stereo_cycle.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1700000000196000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 100
    topic_metadata:
      name: /camera/left/image_raw/compressed
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/CompressedImage
      type_description_hash: 
        RIHS01_15640771531571185e2efc8a100baf923961a4d15d5569652e6cb6691e8e371a
  - message_count: 100
    topic_metadata:
      name: /camera/left/camera_info
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/CameraInfo
      type_description_hash: 
        RIHS01_b3dfd68ff46c9d56c80fd3bd4ed22c7a4ddce8c8348f2f59c299e73118e7e275
  - message_count: 100
    topic_metadata:
      name: /camera/left/tilt
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/Vector3Stamped
      type_description_hash: 
        RIHS01_d4829622288cbb443886e7ea94ea5671a3b1be6bab4ad04224432a65f7d7887a
  - message_count: 100
    topic_metadata:
      name: /camera/right/image_raw/compressed
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/CompressedImage
      type_description_hash: 
        RIHS01_15640771531571185e2efc8a100baf923961a4d15d5569652e6cb6691e8e371a
  - message_count: 100
    topic_metadata:
      name: /camera/right/camera_info
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/CameraInfo
      type_description_hash: 
        RIHS01_b3dfd68ff46c9d56c80fd3bd4ed22c7a4ddce8c8348f2f59c299e73118e7e275
  - message_count: 100
    topic_metadata:
      name: /camera/right/tilt
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/Vector3Stamped
      type_description_hash: 
        RIHS01_d4829622288cbb443886e7ea94ea5671a3b1be6bab4ad04224432a65f7d7887a
  version: 9
