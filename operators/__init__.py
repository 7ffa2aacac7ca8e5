"""bpy floor: sparse rendering in Cycles and background jobs (issue "Sparse rendering in Cycles")."""
