// SPDX-License-Identifier: GPL-3.0-or-later
//
// Flamenco job type: steady an animation rendered in full. Each chunk of frames is one task
// (`cvr recover FRAMES --temporal N`, run by Blender with the Compressive Rendering extension
// installed on the workers): every frame keeps its own samples and is recovered with up to N
// frames on each side, warped onto it along their motion (the Vector pass where the renders
// have one). A task also reads the rendered frames around its chunk (`--neighbours`), so the
// chunks' borders get the windows of one local run. The renders are only read; frames whose
// output exists are skipped, so a requeued job redoes only what is missing.
//
// Install: copy this file into the `scripts/` folder next to the flamenco-manager executable,
// beside compressive_render.js. Tested with Flamenco 3.9-beta1.

const MAX_RADIUS = 4;

// Seconds of silence after which a task's Blender counts as hung (cvr --stall-limit): long enough for a first
// OptiX kernel compile or a large denoise, which report nothing while they run.
const STALL_LIMIT_S = 1800;

const JOB_TYPE = {
    label: "Compressive Steady",
    description: "Recover each frame of an animation rendered in full with its neighbours: a steadier sequence",
    settings: [
        { key: "frames", type: "string", required: true,
          eval: "f'{C.scene.frame_start}-{C.scene.frame_end}'",
          evalInfo: { showLinkButton: true, description: "Scene frame range" },
          description: "Frames to steady. Examples: '1-30', '3, 5-10, 47-327'" },
        { key: "chunk_size", type: "int32", default: 8, propargs: { min: 1 }, visible: "submission",
          description: "Frames per task" },
        { key: "radius", type: "int32", default: 2, propargs: { min: 1, max: MAX_RADIUS }, visible: "submission",
          description: "Frames on each side a frame is recovered with" },
        { key: "input", type: "string", subtype: "file_path", required: true, visible: "submission",
          eval: "abspath(C.scene.render.filepath) + ('' if '#' in C.scene.render.filepath else '####') " +
                "+ (C.scene.render.file_extension if C.scene.render.use_file_extension else '')",
          evalInfo: { showLinkButton: true, description: "The scene's output path" },
          description: "The rendered frames, # where the frame number goes" },
        { key: "output", type: "string", subtype: "file_path", visible: "submission",
          description: "Where the steadied frames go, # where the frame number goes (empty: a folder 'steady' " +
                       "beside the rendered frames, the same file names)" },
        { key: "stall_limit", type: "int32", default: STALL_LIMIT_S, propargs: { min: 0 }, visible: "submission",
          description: "Seconds a task's Blender may go without a line of output or a Cycles status update " +
                       "before it is ended and run again, as a crashed one is; a second stall or crash fails " +
                       "its task (0: never)" },
        { key: "addon_module", type: "string", required: true, default: "bl_ext.user_default.compressive_rendering",
          visible: "submission",
          description: "Python module of the extension on the workers (bl_ext.<repository>.compressive_rendering)" },
    ],
};

function compileJob(job) {
    const settings = checkedSettings(job.settings);
    const output = settings.output ||
        path.join(path.dirname(settings.input), "steady", path.basename(settings.input));
    const chunks = Array.from(frameChunker(settings.frames, settings.chunk_size));
    const allFrames = [].concat(...chunks.map(framesOf));
    for (const chunk of chunks) {
        const frames = framesOf(chunk);
        const first = allFrames.indexOf(frames[0]), last = allFrames.indexOf(frames[frames.length - 1]);
        const around = allFrames.slice(Math.max(0, first - settings.radius), first)
            .concat(allFrames.slice(last + 1, last + 1 + settings.radius));
        const task = author.Task(`steady-${chunk}`, "blender");
        // blender-render with no blend file: the Worker finds Blender and adds {blenderArgs}, and reads the
        // output (progress, the preview PNGs announced with "Saved:")
        const steady = author.Command("blender-render", {
            exe: "{blender}",
            exeArgs: "{blenderArgs}",
            argsBefore: [],
            blendfile: "",
            args: cvrArguments(settings, ["recover", "--progress-lines", "--temporal", `${settings.radius}`]
                               .concat(frames.map((frame) => framePath(settings.input, frame)), ["-o", output])
                               .concat(around.length ? ["--neighbours"]
                                   .concat(around.map((frame) => framePath(settings.input, frame))) : [])),
        });
        steady.totalStepCount = frames.length;
        task.addCommand(steady);
        job.addTask(task);
    }
}

// The Manager validates nothing (a job posted to its API may lack any setting): check each one here.
function checkedSettings(settings) {
    const missing = (key) => settings[key] === undefined || settings[key] === null || settings[key] === "";
    for (const key of ["frames", "chunk_size", "radius", "input", "addon_module"]) {
        if (missing(key)) {
            throw `setting "${key}" is missing`;
        }
    }
    const chunk = Number(settings.chunk_size);
    if (!Number.isInteger(chunk) || chunk < 1) {
        throw `setting "chunk_size" must be a whole number of at least 1, got ${settings.chunk_size}`;
    }
    const radius = Number(settings.radius);
    if (!Number.isInteger(radius) || radius < 1 || radius > MAX_RADIUS) {
        throw `setting "radius" must be a whole number from 1 to ${MAX_RADIUS}, got ${settings.radius}`;
    }
    for (const key of ["input", "output"]) {
        if (!missing(key) && !path.basename(`${settings[key]}`).includes("#")) {
            throw `setting "${key}" must have # where the frame number goes, got "${settings[key]}"`;
        }
    }
    if (!missing("output") && settings.output === settings.input) {
        throw `setting "output" names the rendered frames themselves: name another file`;
    }
    if (!/^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$/.test(settings.addon_module)) {
        throw `setting "addon_module" must be a Python module name, got "${settings.addon_module}"`;
    }
    return Object.assign({}, settings, { chunk_size: chunk, radius: radius, output: missing("output") ? "" :
                                         settings.output, stall_limit: checkedStallLimit(settings) });
}

// The four functions below (and STALL_LIMIT_S above) are compressive_render.js's: each job type is a script of
// its own, and the Manager gives scripts no way to share code.

// `--python-expr` runs the extension's batch entry; the arguments after `--` are cvr's, after the stall limit
// (`cvr --stall-limit`: Flamenco's own task timeout never ends a hung command under a live Worker, and a failed task
// fails the whole job on two Workers (Flamenco 3.9), so cvr ends a hung command, or sees a crashed one, and runs
// it again within the task).
function cvrArguments(settings, cvrArgs) {
    const expression = `from ${settings.addon_module}.cvr_addon import batch; batch.main()`;
    const stall = settings.stall_limit > 0 ? ["--stall-limit", `${settings.stall_limit}`] : [];
    return ["--python-exit-code", "1", "--python-expr", expression, "--"].concat(stall, cvrArgs);
}

// The stall limit in seconds: the default for jobs from before the setting existed, else a whole number >= 0.
function checkedStallLimit(settings) {
    const value = settings.stall_limit;
    if (value === undefined || value === null || value === "") {
        return STALL_LIMIT_S;
    }
    const seconds = Number(value);
    if (!Number.isInteger(seconds) || seconds < 0) {
        throw `setting "stall_limit" must be a whole number of seconds, at least 0, got ${value}`;
    }
    return seconds;
}

// Frames of a chunk as frameChunker writes them: "5", "1-10", "3,5-7".
function framesOf(chunk) {
    const frames = [];
    for (const part of `${chunk}`.split(",")) {
        const bounds = part.trim().split("-").map((v) => parseInt(v, 10));
        const last = bounds.length > 1 ? bounds[1] : bounds[0];
        for (let frame = bounds[0]; frame <= last; frame++) frames.push(frame);
    }
    return frames;
}

// A run of # becomes the zero-padded frame number, as Blender and cvr do.
function framePath(pattern, frame) {
    return pattern.replace(/#+(?!.*#)/, (hashes) => `${frame}`.padStart(hashes.length, "0"));
}
