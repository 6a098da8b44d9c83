add_subdirectory(env)
add_subdirectory(macro)
add_subdirectory(worker)
add_subdirectory(cli)
