# The room table of docs/architecture.md holds: includes between rooms and complete umbrellas.
add_test(NAME architecture_rooms
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_rooms.py ${PROJECT_SOURCE_DIR})
