// SPDX-License-Identifier: GPL-3.0-or-later
//
// Flamenco job type: compressive rendering. Each chunk of frames is rendered
// sparsely by a Blender task (`cvr render --sparse-only`: one multilayer EXR
// per frame with every pass, the mask and the settings), then recovered by a
// task that depends on it (`cvr recover`, run by the same Blender with the
// Compressive Rendering extension installed on the workers). Frames whose
// output exists are skipped, so a requeued job redoes only what is missing.
// Animations (`temporal` not off): every render task is told the whole frame
// range (`--animation`), so all chunks move the lattice and decide alike, and
// each recovery task also reads the sparse files of the frames around its
// chunk (`--neighbours`) and depends on the render tasks that write them.
//
// Install: copy this file into the `scripts/` folder next to the
// flamenco-manager executable (the Manager reads it on every request).
// Tested with Flamenco 3.9-beta1.

const DISTRIBUTIONS = ["lps", "random", "poisson", "grid"];
const METHODS = ["auto", "ss", "triharmonic", "hybrid", "tv", "cs-wavelet", "cs-gradient"];
const BACKENDS = ["auto", "camera", "grid", "mask"];
const DENOISE = ["auto", "on", "off"];
const GUIDES = ["auto", "on", "off"];
// The frames on each side `cvr render --temporal auto` may recover a frame with (solvers.temporal.DEFAULT_RADIUS).
const AUTO_RADIUS = 2;

// Flamenco's Blender add-on evaluates `eval` of a visible setting only when the setting has
// evalInfo.showLinkButton (then the value follows the scene unless the user unlinks it).
function fromScene(expression, fallback, description) {
    return {
        eval: `${expression} if hasattr(C.scene, 'cvr') else ${fallback}`,
        evalInfo: { showLinkButton: true, description: description },
    };
}

// Seconds of silence after which a task's Blender counts as hung (cvr --stall-limit): long enough for a first
// OptiX kernel compile or a large denoise, which report nothing while they run.
const STALL_LIMIT_S = 1800;

const JOB_TYPE = {
    label: "Compressive Render",
    description: "Render a fraction of each frame's pixels in Cycles, then recover the full frames",
    settings: [
        { key: "frames", type: "string", required: true,
          eval: "f'{C.scene.frame_start}-{C.scene.frame_end}'",
          evalInfo: { showLinkButton: true, description: "Scene frame range" },
          description: "Frame range to render. Examples: '47', '1-30', '3, 5-10, 47-327'" },
        { key: "chunk_size", type: "int32", default: 4, propargs: { min: 1 }, visible: "submission",
          description: "Frames per render task; each chunk gets its own recovery task" },
        Object.assign({ key: "fraction", type: "float", required: true, propargs: { min: 0.01, max: 1.0 },
                        visible: "submission", description: "Fraction of each frame's pixels that is rendered" },
                      fromScene("C.scene.cvr.fraction", "0.25", "The scene's Compressive Rendering panel")),
        Object.assign({ key: "distribution", type: "string", required: true, choices: DISTRIBUTIONS,
                        visible: "submission", description: "How the rendered pixels are chosen" },
                      fromScene("C.scene.cvr.distribution", "'lps'", "The scene's Compressive Rendering panel")),
        Object.assign({ key: "method", type: "string", required: true, choices: METHODS, visible: "submission",
                        description: "Recovery method" },
                      fromScene("C.scene.cvr.method", "'auto'", "The scene's Compressive Rendering panel")),
        Object.assign({ key: "backend", type: "string", required: true, choices: BACKENDS, visible: "submission",
                        description: "Sparse rendering back-end (the sparse camera needs CPU or OptiX)" },
                      fromScene("C.scene.cvr.backend", "'auto'", "The scene's Compressive Rendering panel")),
        Object.assign({ key: "denoise", type: "string", required: true, choices: DENOISE, visible: "submission",
                        description: "Denoise the samples on a lattice before recovery (auto: on for volume scenes)" },
                      fromScene("C.scene.cvr.denoise", "'auto'", "The scene's Compressive Rendering panel")),
        Object.assign({ key: "guides", type: "string", required: true, choices: GUIDES, visible: "submission",
                        description: "With denoised samples, recover the colour guided by a full-resolution albedo " +
                                     "render (auto: on for surfaces without emitters)" },
                      fromScene("C.scene.cvr.guides", "'auto'", "The scene's Compressive Rendering panel")),
        Object.assign({ key: "guide_samples", type: "int32", required: true, propargs: { min: 1 },
                        visible: "submission", description: "Samples per pixel of the albedo guide" },
                      fromScene("C.scene.cvr.guide_samples", "16", "The scene's Compressive Rendering panel")),
        { key: "temporal", type: "string", default: "auto", visible: "submission",
          description: "Animations: recover each frame with up to N frames on each side (auto, off or N)" },
        { key: "samples", type: "int32", default: 0, propargs: { min: 0 }, visible: "submission",
          description: "Samples per pixel (0: the scene's)" },
        { key: "stall_limit", type: "int32", default: STALL_LIMIT_S, propargs: { min: 0 }, visible: "submission",
          description: "Seconds a task's Blender may go without a line of output or a Cycles status update " +
                       "before it is ended and run again, as a crashed one is; a second stall or crash fails " +
                       "its task (0: never)" },
        { key: "addon_module", type: "string", required: true, default: "bl_ext.user_default.compressive_rendering",
          visible: "submission",
          description: "Python module of the extension on the workers (bl_ext.<repository>.compressive_rendering)" },

        // render_output_root + add_path_components determine the value of render_output_path.
        { key: "render_output_root", type: "string", subtype: "dir_path", required: true, visible: "submission",
          description: "Base directory of the output; job-specific parts are appended to it" },
        { key: "add_path_components", type: "int32", required: true, default: 0, propargs: { min: 0, max: 32 },
          visible: "submission",
          description: "Number of path components of the current blend file to use in the render output path" },
        { key: "render_output_path", type: "string", subtype: "file_path", editable: false,
          eval: "str(Path(abspath(settings.render_output_root), last_n_dir_parts(settings.add_path_components), jobname, '{timestamp}', '######'))",
          description: "Final file path of the recovered frames (# is the frame number)" },

        { key: "blendfile", type: "string", required: true, description: "Path of the Blend file to render",
          visible: "web" },
    ],
};

function compileJob(job) {
    const settings = checkedSettings(job.settings);
    const renderOutput = renderOutputPath(job);
    settings.render_output_path = renderOutput;
    const renderDir = path.dirname(renderOutput);
    const framePattern = path.basename(renderOutput);
    const sparsePattern = path.join(renderDir, "sparse", `${framePattern}.sparse.exr`);
    const outputPattern = path.join(renderDir, `${framePattern}.exr`);

    const chunks = Array.from(frameChunker(settings.frames, settings.chunk_size));
    const allFrames = [].concat(...chunks.map(framesOf));
    const radius = settings.temporal === "off" ? 0 : settings.temporal === "auto" ? AUTO_RADIUS
        : Number(settings.temporal);
    const renderTasks = [];
    for (const chunk of chunks) {
        const frames = framesOf(chunk);
        const renderTask = author.Task(`render-${chunk}`, "blender");
        const render = author.Command("blender-render", {
            exe: "{blender}",
            exeArgs: "{blenderArgs}",
            argsBefore: [],
            blendfile: settings.blendfile,
            args: cvrArguments(settings, ["render", "--sparse-only", "--progress-lines", "-o", sparsePattern,
                                          "--frames", chunk, "--fraction", shortest(settings.fraction),
                                          "--method", settings.method, "--backend", settings.backend,
                                          "--denoise", settings.denoise, "--guides", settings.guides,
                                          "--guide-samples", `${settings.guide_samples}`,
                                          "--temporal", settings.temporal, "--animation", settings.frames]
                                         .concat(distributionArguments(settings))
                                         .concat(settings.samples > 0 ? ["--samples", `${settings.samples}`] : [])),
        });
        render.totalStepCount = frames.length;  // one "Time:" or "skipping" line per frame
        renderTask.addCommand(render);
        renderTasks.push({ task: renderTask, frames: frames, chunk: chunk });
    }
    for (const { task: renderTask, frames, chunk } of renderTasks) {
        // the frames around the chunk that its windows reach, and the render tasks that write them
        const first = allFrames.indexOf(frames[0]), last = allFrames.indexOf(frames[frames.length - 1]);
        const around = allFrames.slice(Math.max(0, first - radius), first)
            .concat(allFrames.slice(last + 1, last + 1 + radius));
        const neighbourTasks = renderTasks.filter((other) => other.task !== renderTask &&
                                                   other.frames.some((frame) => around.includes(frame)));

        // blender-render with no blend file: the Worker finds Blender and adds {blenderArgs} as for renders,
        // and reads the output (progress, the preview PNGs announced with "Saved:")
        const recoverTask = author.Task(`recover-${chunk}`, "blender");
        const sparseFiles = frames.map((frame) => framePath(sparsePattern, frame));
        const neighbourFiles = around.map((frame) => framePath(sparsePattern, frame));
        const recover = author.Command("blender-render", {
            exe: "{blender}",
            exeArgs: "{blenderArgs}",
            argsBefore: [],
            blendfile: "",
            args: cvrArguments(settings, ["recover", "--progress-lines"].concat(sparseFiles, ["-o", outputPattern])
                               .concat(neighbourFiles.length ? ["--neighbours"].concat(neighbourFiles) : [])),
        });
        recover.totalStepCount = frames.length;
        recoverTask.addCommand(recover);
        job.addTask(renderTask);  // each chunk's render, then its recovery, as the Manager lists them
        recoverTask.addDependency(renderTask);
        for (const other of neighbourTasks) {
            recoverTask.addDependency(other.task);
        }
        job.addTask(recoverTask);
    }
}

// The panel's default distribution (LPS) leaves `--denoise auto` free to render a lattice, as in the panel.
function distributionArguments(settings) {
    return settings.denoise === "auto" && settings.distribution === "lps" ? []
        : ["--distribution", settings.distribution];
}

// The Manager validates nothing (a job posted to its API may lack any setting): check each one here.
function checkedSettings(settings) {
    const missing = (key) => settings[key] === undefined || settings[key] === null || settings[key] === "";
    if (missing("denoise")) {
        settings.denoise = "auto";  // jobs from before the setting existed
    }
    if (missing("guides")) {
        settings.guides = "auto";
    }
    if (missing("guide_samples")) {
        settings.guide_samples = 16;
    }
    if (missing("temporal")) {
        settings.temporal = "auto";  // jobs from before the setting existed
    }
    settings.temporal = `${settings.temporal}`.trim().toLowerCase();
    if (!["auto", "off"].includes(settings.temporal) && !/^[0-9]+$/.test(settings.temporal)) {
        throw `setting "temporal" must be auto, off or a number of frames on each side, got "${settings.temporal}"`;
    }
    for (const key of ["frames", "chunk_size", "fraction", "distribution", "method", "backend", "addon_module",
                       "render_output_path", "blendfile"]) {
        if (missing(key)) {
            throw `setting "${key}" is missing`;
        }
    }
    const fraction = Number(settings.fraction);
    if (!(fraction > 0 && fraction <= 1)) {
        throw `setting "fraction" must be in (0, 1], got ${settings.fraction}`;
    }
    const chunk = Number(settings.chunk_size);
    if (!Number.isInteger(chunk) || chunk < 1) {
        throw `setting "chunk_size" must be a whole number of at least 1, got ${settings.chunk_size}`;
    }
    const guideSamples = Number(settings.guide_samples);
    if (!Number.isInteger(guideSamples) || guideSamples < 1) {
        throw `setting "guide_samples" must be a whole number of at least 1, got ${settings.guide_samples}`;
    }
    const samples = settings.samples === undefined || settings.samples === null ? 0 : Number(settings.samples);
    if (!Number.isInteger(samples) || samples < 0) {
        throw `setting "samples" must be a whole number of at least 0, got ${settings.samples}`;
    }
    for (const [key, allowed] of [["distribution", DISTRIBUTIONS], ["method", METHODS], ["backend", BACKENDS],
                                  ["denoise", DENOISE], ["guides", GUIDES]]) {
        if (!allowed.includes(settings[key])) {
            throw `setting "${key}" must be one of ${allowed.join(", ")}, got "${settings[key]}"`;
        }
    }
    if (!/^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$/.test(settings.addon_module)) {
        throw `setting "addon_module" must be a Python module name, got "${settings.addon_module}"`;
    }
    return Object.assign({}, settings, { fraction: fraction, chunk_size: chunk, samples: samples,
                                         stall_limit: checkedStallLimit(settings), guide_samples: guideSamples });
}

// Blender's float properties are float32: 0.3 arrives as 0.30000001192092896. Seven significant digits
// are what a float32 holds; the shortest text that reads back the same is what the command line gets.
function shortest(value) {
    return `${parseFloat(Number(value).toPrecision(7))}`;
}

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

function renderOutputPath(job) {
    const output = job.settings.render_output_path;
    return output.replace(/{([^}]+)}/g, (match, group0) => {
        switch (group0) {
        case "timestamp":
            return formatTimestampLocal(job.created);
        default:
            return match;
        }
    });
}
