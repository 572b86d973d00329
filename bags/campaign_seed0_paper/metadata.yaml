rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 13043162572171
  starting_time:
    nanoseconds_since_epoch: 54000000000
  message_count: 8457
  topics_with_message_count:
  - topic_metadata:
      name: /cell/inspector/measurement
      type: cell_msgs/msg/CountersinkMeasurement
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_2469972d561ea0ac056942afded661bb272562da617ca4112856e783bcda8d17
    message_count: 616
  - topic_metadata:
      name: /cell/orchestrator/hole_records
      type: cell_msgs/msg/HoleRecord
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_2a453b9b5c844471d40281d7ab619acaa1f708d0559059c26dd107af7d2e2558
    message_count: 308
  - topic_metadata:
      name: /cell/orchestrator/state
      type: cell_msgs/msg/CellState
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_0306a8e33129a6a5df0881ef93337b44cb8f7d9503c86e01e1f587b859d48328
    message_count: 5353
  - topic_metadata:
      name: /cell/feature_extractor/features
      type: cell_msgs/msg/CutFeatures
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_d7f4f36257b0be6ca644c9e5b329b934e7dbe2eca8b5482a51d834311eafbfe7
    message_count: 616
  - topic_metadata:
      name: /cell/sim/cut_physics
      type: cell_msgs/msg/SimCutPhysics
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_6972e5e29ee8889dec3e3b072042a7b2ed7e29f30cf4fbf47191b45619d1d859
    message_count: 616
  - topic_metadata:
      name: /cell/sim/hole_truth
      type: cell_msgs/msg/HoleTruth
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_820ff820e84fcf05f71bf467f60f2c78800bf313c1360ad96666aea92aeac9cf
    message_count: 616
  - topic_metadata:
      name: /cell/gpr/model1/status
      type: cell_msgs/msg/GprStatus
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_b3001d5952483cbcaf8e3511a21fc128eaff4696977df3b5b949daebeb61664d
    message_count: 114
  - topic_metadata:
      name: /cell/gpr/model2/status
      type: cell_msgs/msg/GprStatus
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_b3001d5952483cbcaf8e3511a21fc128eaff4696977df3b5b949daebeb61664d
    message_count: 218
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - campaign_seed0_paper_0.mcap
  files:
  - path: campaign_seed0_paper_0.mcap
    starting_time:
      nanoseconds_since_epoch: 54000000000
    duration:
      nanoseconds: 13043162572171
    message_count: 8457
  custom_data: {}
  ros_distro: jazzy
