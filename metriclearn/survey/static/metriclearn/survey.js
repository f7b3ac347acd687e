/* metriclearn survey: consent, instructions, then each question (start picture, m choices in a random order, one
 * row of letter buttons per prompt) with attention checks among them, on jsPsych 8. A served survey shows the plan the
 * server dealt (question order, choice orders, checks) and the server refuses answers that do not match it; a static
 * one deals its own; an adaptive served survey's plan names only each question's position, and the page asks the server
 * for the question (api/next) when it gets there. The page records what it showed (choice_order) and what was clicked (position); the server or
 * `metriclearn-survey import` maps them back to the dataset's choice index, so nothing here decides which choice was
 * meant. */
(function () {
  "use strict";

  const definition = JSON.parse(document.getElementById("survey-definition").textContent);
  const config = definition.config;
  const server = definition.mode === "server";
  // A JATOS study (metriclearn-survey build --jatos): jatos.js is loaded before this script, and the answers go to
  // JATOS as the component's result data at the end.
  const onJatos = definition.mode === "jatos";
  const LETTERS = "ABCDEFGHIJKLMNOPQRSTUVWXYZ";
  const START_PICTURE = -1;
  const collected = { answers: [], attention: [] };

  function shuffled(items) {
    const copy = items.slice();
    for (let i = copy.length - 1; i > 0; i--) {
      const j = Math.floor(Math.random() * (i + 1));
      [copy[i], copy[j]] = [copy[j], copy[i]];
    }
    return copy;
  }

  function element(tag, attributes, children) {
    const node = document.createElement(tag);
    Object.entries(attributes || {}).forEach(([key, value]) => node.setAttribute(key, value));
    (children || []).forEach((child) => node.append(child));
    return node;
  }

  function html(tag, attributes, markup) {
    const node = element(tag, attributes);
    node.innerHTML = markup;
    return node;
  }

  async function post(path, body) {
    const response = await fetch(path, {
      method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body),
    });
    const reply = await response.json().catch(() => ({ error: `HTTP ${response.status}` }));
    if (!response.ok) throw new Error(reply.error || `HTTP ${response.status}`);
    return reply;
  }

  /* One question or attention check: the start, the pictures in display order, one row of buttons per prompt. */
  class QuestionPlugin {
    constructor(jsPsych) { this.jsPsych = jsPsych; }

    trial(display, trial) {
      if (trial.page.kind === "question" && trial.page.question_id === undefined) this.serve(display, trial);
      else this.show(display, trial);
    }

    /* An adaptive survey's question: the server chooses it when the participant reaches it. */
    async serve(display, trial) {
      const status = element("p", { class: "ml-status", role: "status" }, ["Loading the next question..."]);
      display.replaceChildren(status);
      let reply;
      try {
        reply = await post("api/next", { participant_id: trial.participant_id, token: trial.token });
      } catch (error) {
        status.textContent = `The next question could not be loaded (${error.message}); reload the page to go on.`;
        return;
      }
      if (!reply.page) {  // every question was served already (answered in another tab)
        this.jsPsych.finishTrial({ metriclearn_kind: "question", answers: [], attention: [] });
        return;
      }
      const { question_id, question_position, choice_order, start, pictures } = questionPage(reply.page);
      Object.assign(trial.page, { question_id, question_position, choice_order, start, pictures });
      this.show(display, trial);
    }

    show(display, trial) {
      const page = trial.page;
      const onset = performance.now();
      const chosen = {};
      display.innerHTML = "";
      const root = element("div", { class: "ml-page", "data-kind": page.kind });
      root.append(html("p", { class: "ml-label" }, page.label));
      root.append(element("figure", { class: "ml-start" }, [
        element("img", { src: page.start, alt: "start" }), html("figcaption", {}, "Start"),
      ]));
      const row = element("div", { class: "ml-choices" });
      page.pictures.forEach((src, position) => row.append(element("figure", { class: "ml-choice" }, [
        element("img", { src: src, alt: `choice ${LETTERS[position]}` }), html("figcaption", {}, LETTERS[position]),
      ])));
      root.append(row);
      const next = element("button", { class: "jspsych-btn ml-next", disabled: "" }, ["Next"]);
      const status = element("p", { class: "ml-status", role: "status" });
      page.prompts.forEach((prompt) => {
        const buttons = element("div", { class: "ml-options" });
        page.pictures.forEach((_, position) => {
          const button = element("button", {
            class: "jspsych-btn ml-option", type: "button", "data-prompt": prompt.criterion, "data-position": position,
          }, [LETTERS[position]]);
          button.addEventListener("click", () => {
            chosen[prompt.criterion] = { position: position, rt_ms: performance.now() - onset };
            buttons.querySelectorAll("button").forEach((b) => b.classList.toggle("ml-selected", b === button));
            if (Object.keys(chosen).length === page.prompts.length) next.removeAttribute("disabled");
          });
          buttons.append(button);
        });
        root.append(element("fieldset", { class: "ml-prompt" }, [html("legend", {}, prompt.text), buttons]));
      });
      root.append(next, status);
      display.append(root);

      next.addEventListener("click", async () => {
        next.setAttribute("disabled", "");
        const entries = { answers: [], attention: [] };
        if (page.kind === "check") {
          const answer = chosen.attention;
          entries.attention.push({ check_index: page.check_index, question_id: page.question_id, position: answer.position,
                                   choice_order: page.choice_order, rt_ms: answer.rt_ms });
        } else {
          page.prompts.forEach((prompt) => entries.answers.push({
            question_id: page.question_id, criterion: prompt.criterion, position: chosen[prompt.criterion].position,
            choice_order: page.choice_order, question_position: page.question_position,
            rt_ms: chosen[prompt.criterion].rt_ms,
          }));
        }
        if (server) {
          status.textContent = "Saving...";
          try {
            await post("api/answers", { participant_id: trial.participant_id, token: trial.token, ...entries });
          } catch (error) {
            status.textContent = `Your answers could not be saved (${error.message}). Click Next to try again.`;
            next.removeAttribute("disabled");
            return;
          }
        }
        collected.answers.push(...entries.answers);
        collected.attention.push(...entries.attention);
        display.innerHTML = "";
        this.jsPsych.finishTrial({ metriclearn_kind: page.kind, question_id: page.question_id, ...entries });
      });
    }
  }
  QuestionPlugin.info = {
    name: "metriclearn-question",
    version: "1.0.0",
    parameters: {
      page: { type: jsPsychModule.ParameterType.COMPLEX, default: undefined },
      participant_id: { type: jsPsychModule.ParameterType.STRING, default: undefined },
      token: { type: jsPsychModule.ParameterType.STRING, default: null },
    },
    data: {
      answers: { type: jsPsychModule.ParameterType.COMPLEX },
      attention: { type: jsPsychModule.ParameterType.COMPLEX },
    },
  };

  /* A static survey's plan, dealt here as the server deals a served one (metriclearn.survey.plan): every question in
   * a random order with its choices shuffled, and the attention checks spread evenly among them. */
  function dealPlan() {
    const indices = [...Array(definition.m).keys()];
    const questions = shuffled(definition.questions).map((question, k) => ({
      kind: "question", question_id: question.question_id, question_position: k, choice_order: shuffled(indices),
    }));
    const plan = questions.slice();
    for (let index = 0; index < config.attention_checks; index++) {
      const question = definition.questions[Math.floor(Math.random() * definition.questions.length)];
      const check = { kind: "check", check_index: index, question_id: question.question_id,
                      choice_order: shuffled([START_PICTURE, ...shuffled(indices).slice(0, definition.m - 1)]) };
      plan.splice(Math.round(((index + 1) * questions.length) / (config.attention_checks + 1)) + index, 0, check);
    }
    return plan;
  }

  const byId = new Map(definition.questions.map((q) => [q.question_id, q]));

  /* A dealt or served question step with its pictures in the order dealt. */
  function questionPage(step) {
    const question = byId.get(step.question_id);
    return { ...step, start: question.start, pictures: step.choice_order.map((j) => question.choices[j]) };
  }

  /* The pages of one participant: the plan's pages in its order, less what was answered already (an adaptive
   * survey's question not yet served gets every prompt and its question when it is shown). */
  function pages(plan, answered, checksDone) {
    const done = new Set(answered.map(([q, c]) => `${q}/${c}`));
    const allPrompts = definition.criteria.map((c) => ({ criterion: c.criterion, text: c.prompt }));
    const open = plan.map((step) => {
      if (step.kind === "question" && step.question_id === undefined) return { ...step, prompts: allPrompts };
      const question = byId.get(step.question_id);
      if (step.kind === "check") {
        if (checksDone.includes(step.check_index)) return null;
        return { ...step, start: question.start, prompts: [{ criterion: "attention", text: config.attention_prompt }],
                 pictures: step.choice_order.map((j) => (j === START_PICTURE ? question.start : question.choices[j])) };
      }
      const prompts = definition.criteria.filter((c) => !done.has(`${step.question_id}/${c.criterion}`))
        .map((c) => ({ criterion: c.criterion, text: c.prompt }));
      if (prompts.length === 0) return null;
      return { ...questionPage(step), prompts: prompts };
    }).filter((page) => page !== null);
    open.forEach((page, k) => { page.label = `Question ${k + 1} of ${open.length}`; });
    return open;
  }

  function askParticipantId() {
    return new Promise((resolve) => {
      const input = element("input", { type: "text", id: "ml-participant", autocomplete: "off" });
      const button = element("button", { class: "jspsych-btn", id: "ml-participant-start" }, ["Start"]);
      const form = element("div", { class: "ml-page" }, [html("p", {}, config.participant_question), input, button]);
      document.body.append(form);
      button.addEventListener("click", () => {
        if (!input.value.trim()) return;
        form.remove();
        resolve(input.value.trim());
      });
    });
  }

  function download(result) {
    const blob = new Blob([JSON.stringify(result, null, 1)], { type: "application/json" });
    const link = element("a", { href: URL.createObjectURL(blob), download: `answers-${result.participant_id}.json`,
                                class: "jspsych-btn", id: "ml-download" }, ["Download your answers"]);
    return link;
  }

  function finish(container, result, note) {
    container.innerHTML = "";
    const page = element("div", { class: "ml-page ml-done" }, [html("div", {}, config.completion)]);
    if (note) page.append(html("p", { class: "ml-status" }, note));
    if (definition.mode === "static") {
      page.append(html("p", {}, "Please download your answers and send the file as you were told:"), download(result));
    }
    if (config.completion_url) page.append(element("p", {}, [element("a", { href: config.completion_url }, ["Continue"])]));
    container.append(page);
    window.metriclearnAnswers = result;
    document.body.dataset.surveyDone = "true";
  }

  /* JATOS: wait for jatos.js; the participant id is the study link's parameter, else JATOS's worker id. */
  function jatosParticipant() {
    return new Promise((resolve) => jatos.onLoad(() => {
      const parameter = jatos.urlQueryParameters[config.participant_parameter];
      resolve((parameter && String(parameter).trim()) || `jatos-worker-${jatos.workerId}`);
    }));
  }

  function endJatosStudy(successful, message) {
    // endStudyWithoutRedirect from JATOS 3.9.7 on, endStudyAjax before it: our own end page stays on screen
    return (jatos.endStudyWithoutRedirect || jatos.endStudyAjax)(successful, message);
  }

  async function main() {
    const parameter = new URLSearchParams(window.location.search).get(config.participant_parameter);
    const participantId = onJatos ? await jatosParticipant()
      : (parameter && parameter.trim()) || (await askParticipantId());
    const started = new Date().toISOString();
    let session = { token: null, answered: [], attention: [], plan: null };
    if (server) {
      const key = `metriclearn-token:${definition.questions_sha256}:${participantId}`;
      // A token in the address is one the researcher reissued for a lost browser: keep it, then drop it from the address.
      const reissued = new URLSearchParams(window.location.search).get("token");
      if (reissued) {
        localStorage.setItem(key, reissued);
        const address = new URL(window.location.href);
        address.searchParams.delete("token");
        window.history.replaceState(null, "", address.toString());
      }
      try {
        session = await post("api/session", { participant_id: participantId, token: localStorage.getItem(key) });
      } catch (error) {
        document.body.append(html("div", { class: "ml-page ml-status", id: "ml-error" }, ""));
        document.getElementById("ml-error").textContent = `The survey cannot start: ${error.message}`;
        return;
      }
      localStorage.setItem(key, session.token);
    }
    let declined = false;
    const jsPsych = initJsPsych({ show_progress_bar: true, auto_update_progress_bar: true,
                                  message_progress_bar: config.progress_label });
    const timeline = [
      {
        type: jsPsychHtmlButtonResponse, stimulus: config.consent, choices: [config.consent_button, config.decline_button],
        on_finish: (data) => { if (data.response !== 0) { declined = true; jsPsych.abortExperiment(config.declined); } },
      },
      { type: jsPsychInstructions, pages: config.instructions, show_clickable_nav: true },
      ...pages(session.plan || dealPlan(), session.answered, session.attention).map((page) => ({
        type: QuestionPlugin, page: page, participant_id: participantId, token: session.token,
      })),
    ];
    await jsPsych.run(timeline);
    if (declined) {
      if (onJatos) await endJatosStudy(false, "declined");
      return;
    }
    const result = {
      format: "metriclearn-survey-answers", version: 1, questions_sha256: definition.questions_sha256,
      participant_id: participantId, started: started, finished: new Date().toISOString(),
      user_agent: navigator.userAgent, answers: collected.answers, attention: collected.attention,
    };
    let note = "";
    try {
      if (server) await post("api/finish", { participant_id: participantId, token: session.token });
      else if (onJatos) {
        await jatos.submitResultData(JSON.stringify(result));  // one line of JSON: JATOS's plain-text export stays one per line
        await endJatosStudy(true, "finished");
      } else if (config.submit_url) await post(config.submit_url, result);
    } catch (error) {
      note = `Your answers could not be sent (${error.message}).`;
    }
    finish(jsPsych.getDisplayElement(), result, note);
  }

  main();
})();
