<?xml version="1.0" encoding="UTF-8"?>
<!--
  SROS2 access-control policy of ncs_ltl: the transport-level answer to "who is obeyed" on a full
  ROS 2 Jazzy install, where the DDS security plugins are available (the Fast DDS wheel from the
  package index does not ship them). Each node runs in its own enclave and may publish and
  subscribe only the topics of its role; with ROS_SECURITY_STRATEGY=Enforce a participant without
  the run's certificates cannot join at all, and one with another role's cannot publish its topics.

    ros2 security create_keystore keystore
    ros2 security generate_artifacts -k keystore -p security/ncs_ltl.policy.xml
    export ROS_SECURITY_KEYSTORE=$PWD/keystore ROS_SECURITY_ENABLE=true ROS_SECURITY_STRATEGY=Enforce
    ros2 run ncs_ltl plant, with the ROS arguments "-e /ncs_ltl/plant" (and so on for each node)

  Topic names are relative to the profile's namespace (ns="/": /ncs/state, /clock). For a system
  under a namespace, copy the profiles with ns="/robot1" (their topics become /robot1/ncs/...).
  Besides its own topics every node has what any rclpy node uses: it publishes /rosout and
  /parameter_events and answers its parameter services (ros2 param). The test suite checks the
  policy against the topics each node really publishes and subscribes (from the ROS graph).
-->
<policy version="0.2.0">
  <enclaves>
    <enclave path="/ncs_ltl/plant">
      <profiles>
        <profile ns="/" node="plant">
          <topics publish="ALLOW">
            <topic>ncs/state</topic>
            <topic>ncs/ground_truth</topic>
            <topic>ncs/run_info</topic>
            <topic>clock</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>ncs/packet</topic>
            <topic>ncs/run_info</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/ncs_ltl/controller">
      <profiles>
        <profile ns="/" node="controller">
          <topics publish="ALLOW">
            <topic>ncs/packet</topic>
            <topic>ncs/run_info</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>ncs/state</topic>
            <topic>ncs/run_info</topic>
            <topic>clock</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/ncs_ltl/recorder">
      <profiles>
        <profile ns="/" node="recorder">
          <topics publish="ALLOW">
            <topic>ncs/run_info</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>ncs/state</topic>
            <topic>ncs/packet</topic>
            <topic>ncs/ground_truth</topic>
            <topic>ncs/run_info</topic>
            <topic>clock</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/ncs_ltl/replay">
      <profiles>
        <profile ns="/" node="replay">
          <topics publish="ALLOW">
            <topic>ncs/state</topic>
            <topic>ncs/packet</topic>
            <topic>ncs/ground_truth</topic>
            <topic>ncs/run_info</topic>
            <topic>clock</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
