"""robosuite (MuJoCo) behind the common adapter: the fast adapter (:mod:`.adapter`), its control step
(:mod:`.control`) and robosuite's own source tasks, Lift and Stack (:mod:`.tasks`). Importing this
package imports nothing: robosuite itself is imported when a scene is first built."""
