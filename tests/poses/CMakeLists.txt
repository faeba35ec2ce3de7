# Poses for real sensors: mounts, pose files, the live pose stream, turntables (in process), and
# POSE over the socket end to end (the real fccmeshd).
add_library(fcc_pose_rec STATIC pose_rec.c)
target_link_libraries(fcc_pose_rec PUBLIC fcc_drivers)
fccmesh_test(poses SOURCES test_poses.c LIBS fcc_pose_rec fcc_drivers fcc_grid fcc_sim Threads::Threads TIMEOUT 120)
fccmesh_test(daemon_pose SOURCES test_daemon_pose.c ${CMAKE_SOURCE_DIR}/tests/daemon/harness.c
             LIBS fcc_pose_rec fcc_client fcc_proto fcc_march fcc_grid fcc_drivers fcc_sim TIMEOUT 300)
add_dependencies(test_daemon_pose fccmeshd fccmesh-pose)
